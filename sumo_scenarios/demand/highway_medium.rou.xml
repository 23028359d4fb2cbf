<?xml version="1.0" encoding="UTF-8"?>
<!-- Highway network, demand "medium": 1500 veh/h per main lane (3000 veh/h on the two main lanes)
     and 750 veh/h on the on-ramp; origin-destination split main-main 85 %, main-ramp 15 %, ramp-main
     75 %, ramp-ramp 25 %; Poisson arrivals (period exp(rate per s)). -->
<routes>
    <route id="main_in_main_out_r" edges="main_in weave main_out"/>
    <route id="main_in_ramp_out_r" edges="main_in weave ramp_out"/>
    <route id="ramp_in_main_out_r" edges="ramp_in weave main_out"/>
    <route id="ramp_in_ramp_out_r" edges="ramp_in weave ramp_out"/>
    <flow id="main_in_main_out" type="car" begin="0" end="86400" route="main_in_main_out_r" period="exp(0.7083)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="main_in_ramp_out" type="car" begin="0" end="86400" route="main_in_ramp_out_r" period="exp(0.1250)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="ramp_in_main_out" type="car" begin="0" end="86400" route="ramp_in_main_out_r" period="exp(0.1562)" departLane="best" departSpeed="desired" departPos="base"/>
    <flow id="ramp_in_ramp_out" type="car" begin="0" end="86400" route="ramp_in_ramp_out_r" period="exp(0.0521)" departLane="best" departSpeed="desired" departPos="base"/>
</routes>
