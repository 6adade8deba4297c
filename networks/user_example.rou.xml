<?xml version="1.0" encoding="UTF-8"?>
<!-- A user's own demand for the worked example of docs/roads.md, as SUMO reads it: a truck
     at 80 km/h on the right lane 120 m ahead of where sumo_lc inserts its ego, and cars on
     the middle and left lanes. -->
<routes>
    <vType id="truck" vClass="truck" length="12.0" maxSpeed="22.22" accel="1.0" decel="4.0"
           sigma="0"/>
    <vType id="car" length="4.5" maxSpeed="36.0" speedFactor="normc(1,0.08,0.8,1.2)"
           sigma="0.5" laneChangeModel="SL2015"/>
    <route id="main" edges="main"/>
    <vehicle id="truck1" type="truck" route="main" depart="0" departLane="0" departPos="320"
             departSpeed="22.22"/>
    <flow id="middle" type="car" route="main" begin="0" end="600" vehsPerHour="600"
          departLane="1" departSpeed="max"/>
    <flow id="left" type="car" route="main" begin="0" end="600" vehsPerHour="400"
          departLane="2" departSpeed="max"/>
</routes>
