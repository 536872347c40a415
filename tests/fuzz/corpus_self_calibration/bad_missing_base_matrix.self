sensor = 1
base_bias = 0 0 0
rest = 0 0 1 0.004 90
