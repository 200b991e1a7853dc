<?xml version="1.0"?>
<!--
  JSBSim output directive for `washout-sim live - -input jsbsim` (README, Real time).

  Streams, over UDP to 127.0.0.1:5139 at 120 Hz, the aircraft cues the washout needs:
  the specific force at the pilot's eyepoint (a-pilot, body FRD, ft/s^2: JSBSim's
  accelerations/a-pilot-x/y/z-ft_sec2, which are f = a - g at the eyepoint), the body rates
  and the attitude. JSBSim puts the simulation time first on each line; the order of the
  properties below is the order washout-sim reads them in: do not change it.

  Use: `JSBSim - -script=... aircraft_scenarios/jsbsim-output-live.xml`, FlightGear's
  `- -prop:/sim/jsbsim/output-directive-file=...`, or FGFDMExec.set_output_directive(path)
  from Python. Change port and rate to match `washout-sim live - -listen udp://HOST:PORT`.
-->
<output name="127.0.0.1" type="SOCKET" protocol="UDP" port="5139" rate="120">
  <property> accelerations/a-pilot-x-ft_sec2 </property>
  <property> accelerations/a-pilot-y-ft_sec2 </property>
  <property> accelerations/a-pilot-z-ft_sec2 </property>
  <property> velocities/p-rad_sec </property>
  <property> velocities/q-rad_sec </property>
  <property> velocities/r-rad_sec </property>
  <property> attitude/phi-rad </property>
  <property> attitude/theta-rad </property>
  <property> attitude/psi-rad </property>
</output>
