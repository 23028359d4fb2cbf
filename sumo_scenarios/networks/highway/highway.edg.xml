<?xml version="1.0" encoding="UTF-8"?>
<!-- 2+1 lanes: two main lanes, and an auxiliary lane from the on-ramp to the off-ramp.  Lane index 0 is the
     rightmost lane; on the weave edge: 0 = auxiliary lane, 1 = right main lane, 2 = left main lane.  Speed
     limits at highway scale: 30 m/s (108 km/h) on the main line and the weaving section, 25 m/s (90 km/h)
     on the ramps.  The robot and the humans need the speed-band value functions here
     (value_function.path = "auto:bands-cheap"; reachability.bands). -->
<edges>
    <edge id="main_in"  from="main_start"  to="weave_start" numLanes="2" speed="30.0" width="3.7" priority="3"/>
    <edge id="weave"    from="weave_start" to="weave_end"   numLanes="3" speed="30.0" width="3.7" priority="3"/>
    <edge id="main_out" from="weave_end"   to="main_end"    numLanes="2" speed="30.0" width="3.7" priority="3"/>
    <edge id="ramp_in"  from="ramp_start"  to="weave_start" numLanes="1" speed="25.0" width="3.7" priority="1"
          shape="500.0,-80.0 850.0,-7.4 1000.0,-7.4"/>
    <edge id="ramp_out" from="weave_end"   to="ramp_end"    numLanes="1" speed="25.0" width="3.7" priority="1"
          shape="1500.0,-7.4 1650.0,-7.4 2000.0,-80.0"/>
</edges>
