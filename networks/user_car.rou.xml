<?xml version="1.0" encoding="UTF-8"?>
<!-- A second route file of the user's demand for the worked example of docs/roads.md: one
     car on the right lane behind the truck of user_example.rou.xml, faster than it; the
     scenario user_takeover takes it over as the ego. -->
<routes>
    <vType id="commuter" length="4.6" width="1.8" maxSpeed="36.0" accel="2.6" decel="4.5"
           speedFactor="1" speedDev="0" sigma="0"/>
    <vehicle id="car1" type="commuter" depart="0" departLane="0" departPos="100"
             departSpeed="30">
        <route edges="main"/>
    </vehicle>
</routes>
