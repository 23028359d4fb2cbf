<?xml version="1.0" encoding="UTF-8"?>
<!-- Two-lane merge/diverge along +x (the paper's side-by-side swap): two one-lane roads merge at x = 0
     into a 135 m two-lane weaving section, which diverges at x = 135 into two one-lane roads. -->
<nodes>
    <node id="left_start"  x="-300.0" y="20.0"/>
    <node id="right_start" x="-300.0" y="-23.7"/>
    <node id="merge"       x="0.0"    y="0.0" type="priority"/>
    <node id="diverge"     x="135.0"  y="0.0" type="priority"/>
    <node id="left_end"    x="435.0"  y="20.0"/>
    <node id="right_end"   x="435.0"  y="-23.7"/>
</nodes>
