<?xml version="1.0" encoding="UTF-8"?>
<!-- Two-lane merge/diverge, demand "medium": 600 veh/h in all, equal shares over the four
     origin-destination pairs (half of them swap lanes in the 135 m section); Poisson arrivals. -->
<routes>
    <route id="in_left_out_left_r" edges="in_left weave out_left"/>
    <route id="in_left_out_right_r" edges="in_left weave out_right"/>
    <route id="in_right_out_left_r" edges="in_right weave out_left"/>
    <route id="in_right_out_right_r" edges="in_right weave out_right"/>
    <flow id="in_left_out_left" type="car" begin="0" end="86400" route="in_left_out_left_r" period="exp(0.0417)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="in_left_out_right" type="car" begin="0" end="86400" route="in_left_out_right_r" period="exp(0.0417)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="in_right_out_left" type="car" begin="0" end="86400" route="in_right_out_left_r" period="exp(0.0417)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="in_right_out_right" type="car" begin="0" end="86400" route="in_right_out_right_r" period="exp(0.0417)" departLane="best" departSpeed="desired" departPos="base"/>
</routes>
