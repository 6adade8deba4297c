<?xml version="1.0" encoding="UTF-8"?>
<!-- Straight two-lane road for sumo_lc: 2000 m along +x. Rebuild: python -m sumo_lc.network build -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="end" x="2000.0" y="0.0" type="priority"/>
</nodes>
