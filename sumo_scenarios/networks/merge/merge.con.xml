<?xml version="1.0" encoding="UTF-8"?>
<!-- Each incoming road feeds its own lane; each weave lane feeds its own outgoing road. -->
<connections>
    <connection from="in_left"  to="weave"     fromLane="0" toLane="1"/>
    <connection from="in_right" to="weave"     fromLane="0" toLane="0"/>
    <connection from="weave"    to="out_left"  fromLane="1" toLane="0"/>
    <connection from="weave"    to="out_right" fromLane="0" toLane="0"/>
</connections>
