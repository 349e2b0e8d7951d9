# One bearing-only measurement (seed 002: bearing measured counter-clockwise
# from the vehicle's own heading, in [0, 2*pi)).
uint8 SOURCE_VEHICLE=0
uint8 SOURCE_TARGET=1
uint8 source_type                 # SOURCE_VEHICLE or SOURCE_TARGET
string source_id                  # id of the observed vehicle or target
float64 bearing                   # rad, CCW from own heading, [0, 2*pi)
float64 elevation                 # rad, above the horizontal plane (NaN if not measured)
