<?xml version="1.0"?>
<!--
  FlightGear generic protocol for washout-sim's live command with input flightgear (README,
  Live inputs). Copy this file into FlightGear's Protocol/ folder ($FG_ROOT/Protocol/) and
  start FlightGear with the option (two dashes before "generic"; XML comments cannot hold
  them):

    generic=socket,out,120,127.0.0.1,5139,udp,washout-sim-flightgear

  (120 Hz, to the address washout-sim live listens on, udp://127.0.0.1:5139). One line per
  datagram: the simulation time, the specific force at the pilot's eyepoint in body axes
  (ft/s^2), the Euler angle rates (deg/s) and the Euler angles (deg), comma-separated.
-->
<PropertyList>
  <generic>
    <output>
      <line_separator>newline</line_separator>
      <var_separator>,</var_separator>
      <chunk><name>t</name><type>double</type><format>%.4f</format>
        <node>/sim/time/elapsed-sec</node></chunk>
      <chunk><name>ax</name><type>double</type><format>%.5f</format>
        <node>/accelerations/pilot/x-accel-fps_sec</node></chunk>
      <chunk><name>ay</name><type>double</type><format>%.5f</format>
        <node>/accelerations/pilot/y-accel-fps_sec</node></chunk>
      <chunk><name>az</name><type>double</type><format>%.5f</format>
        <node>/accelerations/pilot/z-accel-fps_sec</node></chunk>
      <chunk><name>phidot</name><type>double</type><format>%.5f</format>
        <node>/orientation/roll-rate-degps</node></chunk>
      <chunk><name>thetadot</name><type>double</type><format>%.5f</format>
        <node>/orientation/pitch-rate-degps</node></chunk>
      <chunk><name>psidot</name><type>double</type><format>%.5f</format>
        <node>/orientation/yaw-rate-degps</node></chunk>
      <chunk><name>roll</name><type>double</type><format>%.5f</format>
        <node>/orientation/roll-deg</node></chunk>
      <chunk><name>pitch</name><type>double</type><format>%.5f</format>
        <node>/orientation/pitch-deg</node></chunk>
      <chunk><name>heading</name><type>double</type><format>%.5f</format>
        <node>/orientation/heading-deg</node></chunk>
    </output>
  </generic>
</PropertyList>
