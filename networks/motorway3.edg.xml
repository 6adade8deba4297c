<?xml version="1.0" encoding="UTF-8"?>
<!-- Lanes 0 (right), 1 (middle), 2 (left); 3.5 m lanes, limit 36.11 m/s (130 km/h). -->
<edges>
    <edge id="road" from="start" to="end" priority="1" numLanes="3" speed="36.11" width="3.5"/>
</edges>
