"""The plant's data, pure: the frame table (rotor positions, spins, yaw factors by
FRAME_CLASS and FRAME_TYPE), the rotors' constants and allocation, and the environment's facade
(wind, Dryden turbulence and disturbances, with their noise drawn from a generator passed in)."""
