<?xml version="1.0" encoding="UTF-8"?>
<!-- One straight edge of three 3.5 m lanes, limit 33.33 m/s (120 km/h). -->
<edges>
    <edge id="main" from="a" to="b" priority="1" numLanes="3" speed="33.33" width="3.5"/>
</edges>
