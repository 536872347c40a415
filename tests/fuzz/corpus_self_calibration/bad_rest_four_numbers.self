sensor = 0
base_bias = 0 0 0
base_matrix = 1 0 0 0 1 0 0 0 1
rest = 0 0 1 0.004
