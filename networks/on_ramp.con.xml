<?xml version="1.0" encoding="UTF-8"?>
<!-- The ramp feeds the acceleration lane (merge_lane_0), which has no successor: it ends. -->
<connections>
    <connection from="main_in" to="merge_lane" fromLane="0" toLane="1"/>
    <connection from="main_in" to="merge_lane" fromLane="1" toLane="2"/>
    <connection from="ramp" to="merge_lane" fromLane="0" toLane="0"/>
    <connection from="merge_lane" to="main_out" fromLane="1" toLane="0"/>
    <connection from="merge_lane" to="main_out" fromLane="2" toLane="1"/>
</connections>
