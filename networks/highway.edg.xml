<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane 0 (right) = ego lane, lane 1 (left) = target lane; 3.5 m lanes, limit 36.11 m/s (130 km/h). -->
<edges>
    <edge id="road" from="start" to="end" priority="1" numLanes="2" speed="36.11" width="3.5"/>
</edges>
