<?xml version="1.0" encoding="UTF-8"?>
<!-- Highway weaving section along +x (east).  Main line y = 0 (left border of the edges, lanes spread to
     the right); the on-ramp joins the auxiliary lane at x = 500, the off-ramp leaves it at x = 900. -->
<nodes>
    <node id="main_start" x="0.0"    y="0.0"/>
    <node id="weave_start" x="500.0" y="0.0" type="priority"/>
    <node id="weave_end" x="900.0"  y="0.0" type="priority"/>
    <node id="main_end" x="1400.0"  y="0.0"/>
    <node id="ramp_start" x="200.0" y="-60.0"/>
    <node id="ramp_end" x="1200.0"  y="-60.0"/>
</nodes>
