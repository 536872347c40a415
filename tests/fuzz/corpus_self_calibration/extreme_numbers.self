sensor = 0
base_bias = 0 0 0
base_matrix = 1 0 0 0 1 0 0 0 1
# refined from the rests
bias = 0 0 0
matrix = 1e308 0 0 0 1e-308 0 0 0 1
