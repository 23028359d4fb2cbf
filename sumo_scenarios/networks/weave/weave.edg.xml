<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane index 0 is the rightmost lane.  On the weave edge: 0 = auxiliary lane, 1 = right main lane,
     2 = left main lane.  Speeds are scaled (11 m/s) so that the robot and the traffic stay inside the
     velocity box of the HJI grid (1-12 m/s), as on the paper's test track. -->
<edges>
    <edge id="main_in"  from="main_start"  to="weave_start" numLanes="2" speed="11.0" width="3.7" priority="3"/>
    <edge id="weave"    from="weave_start" to="weave_end"   numLanes="3" speed="11.0" width="3.7" priority="3"/>
    <edge id="main_out" from="weave_end"   to="main_end"    numLanes="2" speed="11.0" width="3.7" priority="3"/>
    <edge id="ramp_in"  from="ramp_start"  to="weave_start" numLanes="1" speed="11.0" width="3.7" priority="1"
          shape="200.0,-60.0 420.0,-7.4 500.0,-7.4"/>
    <edge id="ramp_out" from="weave_end"   to="ramp_end"    numLanes="1" speed="11.0" width="3.7" priority="1"
          shape="900.0,-7.4 980.0,-7.4 1200.0,-60.0"/>
</edges>
