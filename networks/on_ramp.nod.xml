<?xml version="1.0" encoding="UTF-8"?>
<!-- On-ramp for sumo_lc (networks/README.md): a two-lane main road, a one-lane ramp joining it
     at x = 1000 m as an acceleration lane that ends at x = 1250 m. -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="ramp_start" x="500.0" y="-60.0" type="priority"/>
    <node id="merge" x="1000.0" y="0.0" type="priority"/>
    <node id="lane_end" x="1250.0" y="0.0" type="priority"/>
    <node id="end" x="2500.0" y="0.0" type="priority"/>
</nodes>
