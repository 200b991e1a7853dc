"""Rig-side wire formats and transports: FlyPT/SimTools output strings, the MOOG 6DOF2000E
command packet and its sequence, serial ports (:mod:`.flypt`, :mod:`.moog`, :mod:`.serial_port`)."""
