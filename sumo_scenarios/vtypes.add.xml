<?xml version="1.0" encoding="UTF-8"?>
<!-- Vehicle types.  "robot" and "human" are X1-sized (3.797 m x 1.87 m), the boxes the HJI value function
     assumes; both are driven by the plugin through moveToXY (the "human" type is also used when SUMO
     drives the human, behaviour "sumo").  "car" is the surrounding traffic (sublane lane changing).  maxSpeed
     40 m/s: the top speed band; on each network the lane speed limits bound the SUMO-driven cars (at most
     lane limit x speedFactor: 11 m/s for "human", 12.1 m/s for "car" on the 11 m/s weave/merge lanes, just
     above the paper grid's 12 m/s v_H axis: such pairs are clamped).  The plugin-driven humans have their
     own top speed, humans.N.max_speed (weaving_cosim/cosim/humans.py). -->
<additional>
    <vType id="robot" vClass="passenger" length="3.797" width="1.87" minGap="2.0" maxSpeed="40.0"
           accel="2.8" decel="8.0" emergencyDecel="9.0" sigma="0.0" color="1,0,0"
           latAlignment="arbitrary" maxSpeedLat="2.0"/>
    <vType id="human" vClass="passenger" length="3.797" width="1.87" minGap="2.0" maxSpeed="40.0"
           accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0.5" color="0,0,1" speedFactor="1.0"
           latAlignment="center" maxSpeedLat="2.0" lcStrategic="1.0" lcCooperative="1.0"/>
    <vType id="car" vClass="passenger" length="4.5" width="1.8" minGap="2.5" maxSpeed="40.0"
           accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0.5" speedFactor="normc(1.0,0.08,0.8,1.1)"
           latAlignment="center" maxSpeedLat="1.5" lcSublane="1.0" color="0.8,0.8,0.8"/>
</additional>
