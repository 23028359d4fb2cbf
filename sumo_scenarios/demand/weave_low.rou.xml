<?xml version="1.0" encoding="UTF-8"?>
<!-- Weaving network, demand "low": 600 veh/h in all, split over the four origin-destination
     pairs (main-main 55 %, main-ramp 15 %, ramp-main 20 %, ramp-ramp 10 %); Poisson arrivals. -->
<routes>
    <route id="main_in_main_out_r" edges="main_in weave main_out"/>
    <route id="main_in_ramp_out_r" edges="main_in weave ramp_out"/>
    <route id="ramp_in_main_out_r" edges="ramp_in weave main_out"/>
    <route id="ramp_in_ramp_out_r" edges="ramp_in weave ramp_out"/>
    <flow id="main_in_main_out" type="car" begin="0" end="86400" route="main_in_main_out_r" period="exp(0.0917)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="main_in_ramp_out" type="car" begin="0" end="86400" route="main_in_ramp_out_r" period="exp(0.0250)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="ramp_in_main_out" type="car" begin="0" end="86400" route="ramp_in_main_out_r" period="exp(0.0333)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="ramp_in_ramp_out" type="car" begin="0" end="86400" route="ramp_in_ramp_out_r" period="exp(0.0167)" departLane="best" departSpeed="desired" departPos="base"/>
</routes>
