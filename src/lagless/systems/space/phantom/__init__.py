"""The virtual PHANToM Premium 1.5 of the space system: its parameters (:mod:`.params`),
joint-space dynamics (:mod:`.dynamics`), joint PID (:mod:`.pid`), compiled kernels
(:mod:`.kernels`) and the robot that composes them (:mod:`.robot`)."""
