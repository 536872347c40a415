sensor = 16
