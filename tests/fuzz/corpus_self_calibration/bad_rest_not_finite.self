sensor = 0
base_bias = 0 0 0
base_matrix = 1 0 0 0 1 0 0 0 1
rest = 0 0 nan 0.004 90
rest = 0 inf 1 0.004 90
