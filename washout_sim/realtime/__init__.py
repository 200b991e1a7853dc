"""Real time: a loop paced to the wall clock, cues in and actuator commands out over UDP.

* :mod:`.pacer`: absolute deadlines from a monotonic clock, lateness and overruns;
* :mod:`.packets`: the binary command packet and the input formats;
* :mod:`.template`: text command packets, a template parsed once and bounded;
* :mod:`.udp`: ``udp://HOST:PORT`` addresses, a sender and a non-blocking receiver;
* :mod:`.paced`: ``fly --realtime``, one motion step per deadline;
* :mod:`.live`: ``washout-sim live``, the motion side on cues from a running simulator;
* :mod:`.listen`: ``washout-sim listen``, what a rig would receive, for bench tests.
"""
