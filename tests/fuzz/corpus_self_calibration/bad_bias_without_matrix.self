sensor = 0
base_bias = 0 0 0
base_matrix = 1 0 0 0 1 0 0 0 1
bias = 0.01 0 0
residual = 0.001
