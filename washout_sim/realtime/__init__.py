"""Real time: a loop paced to the wall clock, cues in and actuator commands out (UDP, serial).

* :mod:`.pacer`: absolute deadlines from a monotonic clock, lateness and overruns;
* :mod:`.packets`: the binary command packet and the input formats;
* :mod:`.template`: text command packets, a template parsed once and bounded;
* :mod:`.udp`: ``udp://HOST:PORT`` addresses, a sender and a non-blocking receiver;
* :mod:`.paced`: ``fly --realtime``, one motion step per deadline;
* :mod:`.live`: ``washout-sim live``, the motion side on cues from a running simulator;
* :mod:`.listen`: ``washout-sim listen``, what a rig would receive, for bench tests;
* :mod:`.names`: the names of the output and input formats (the CLI's help);
* :mod:`.outputs`: the registry of ``--send-format`` s and the rig's rate;
* :mod:`.rig`: rig formats (FlyPT/SimTools strings, MOOG 6DOF2000E), serial ports, rig
  profiles (``live --rig``);
* :mod:`.sim`: simulator inputs (X-Plane data output and dataref subscription,
  FlightGear's generic protocol).
"""
