<?xml version="1.0" encoding="UTF-8"?>
<!-- Main road: 2 lanes of 3.5 m at 36.11 m/s (130 km/h); between merge and lane_end a third
     lane on the right (index 0), the acceleration lane, continuing the ramp (1 lane, 22.22 m/s,
     80 km/h). The ramp's shape ends on the acceleration lane's left edge line (y = -7 m). -->
<edges>
    <edge id="main_in" from="start" to="merge" priority="2" numLanes="2" speed="36.11" width="3.5"/>
    <edge id="ramp" from="ramp_start" to="merge" priority="1" numLanes="1" speed="22.22" width="3.5"
          shape="500.00,-60.00 700.00,-30.00 850.00,-12.00 950.00,-7.50 1000.00,-7.00"/>
    <edge id="merge_lane" from="merge" to="lane_end" priority="2" numLanes="3" speed="36.11" width="3.5"/>
    <edge id="main_out" from="lane_end" to="end" priority="2" numLanes="2" speed="36.11" width="3.5"/>
</edges>
