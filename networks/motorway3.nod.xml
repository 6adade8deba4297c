<?xml version="1.0" encoding="UTF-8"?>
<!-- Straight three-lane motorway for sumo_lc (networks/README.md): 5000 m along +x. -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="end" x="5000.0" y="0.0" type="priority"/>
</nodes>
