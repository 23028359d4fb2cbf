<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane index 0 is the rightmost lane.  Edge shapes are the left border of the edge (lanes spread to the
     right): lane centres at y = -1.85 (left) and y = -5.55 (right) on the straight parts.  Scaled speed
     (11 m/s) as on the paper's test track, inside the HJI grid's velocity box. -->
<edges>
    <edge id="in_left"   from="left_start"  to="merge"     numLanes="1" speed="11.0" width="3.7" priority="2"
          shape="-300.0,20.0 -80.0,0.0 0.0,0.0"/>
    <edge id="in_right"  from="right_start" to="merge"     numLanes="1" speed="11.0" width="3.7" priority="2"
          shape="-300.0,-23.7 -80.0,-3.7 0.0,-3.7"/>
    <edge id="weave"     from="merge"       to="diverge"   numLanes="2" speed="11.0" width="3.7" priority="2"/>
    <edge id="out_left"  from="diverge"     to="left_end"  numLanes="1" speed="11.0" width="3.7" priority="2"
          shape="135.0,0.0 215.0,0.0 435.0,20.0"/>
    <edge id="out_right" from="diverge"     to="right_end" numLanes="1" speed="11.0" width="3.7" priority="2"
          shape="135.0,-3.7 215.0,-3.7 435.0,-23.7"/>
</edges>
