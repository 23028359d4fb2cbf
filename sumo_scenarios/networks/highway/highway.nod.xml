<?xml version="1.0" encoding="UTF-8"?>
<!-- Highway weaving section at real scale along +x (east).  Main line y = 0 (left border of the edges,
     lanes spread to the right); the on-ramp joins the auxiliary lane at x = 1000, the off-ramp leaves it
     at x = 1500: a 500 m weaving section. -->
<nodes>
    <node id="main_start" x="0.0"    y="0.0"/>
    <node id="weave_start" x="1000.0" y="0.0" type="priority"/>
    <node id="weave_end" x="1500.0"  y="0.0" type="priority"/>
    <node id="main_end" x="2500.0"  y="0.0"/>
    <node id="ramp_start" x="500.0" y="-80.0"/>
    <node id="ramp_end" x="2000.0"  y="-80.0"/>
</nodes>
