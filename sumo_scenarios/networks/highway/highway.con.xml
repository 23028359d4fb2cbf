<?xml version="1.0" encoding="UTF-8"?>
<!-- The main lanes continue straight; the on-ramp feeds the auxiliary lane, which feeds the off-ramp (as in the weave network). -->
<connections>
    <connection from="main_in"  to="weave"    fromLane="0" toLane="1"/>
    <connection from="main_in"  to="weave"    fromLane="1" toLane="2"/>
    <connection from="ramp_in"  to="weave"    fromLane="0" toLane="0"/>
    <connection from="weave"    to="main_out" fromLane="1" toLane="0"/>
    <connection from="weave"    to="main_out" fromLane="2" toLane="1"/>
    <connection from="weave"    to="ramp_out" fromLane="0" toLane="0"/>
</connections>
