<?xml version="1.0" encoding="UTF-8"?>
<!-- Two-lane S-curve for sumo_lc (networks/README.md): 800 m straight, a left bend (radius 400 m,
     45 degrees), a right bend (radius 600 m, 45 degrees), 800 m straight. -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="left_start" x="800.000000" y="0.000000" type="priority"/>
    <node id="right_start" x="1082.842712" y="117.157288" type="priority"/>
    <node id="right_end" x="1507.106781" y="292.893219" type="priority"/>
    <node id="end" x="2307.106781" y="292.893219" type="priority"/>
</nodes>
