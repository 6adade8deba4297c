<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-21T13:07:57.582732+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="on_ramp.nod.xml"/>
        <edge-files value="on_ramp.edg.xml"/>
        <connection-files value="on_ramp.con.xml"/>
    </input>

    <output>
        <output-file value="on_ramp.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-internal-links value="true"/>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,-60.00,2500.00,0.00" origBoundary="0.00,-60.00,2500.00,0.00" projParameter="!"/>

    <edge id="main_in" from="start" to="merge" priority="2">
        <lane id="main_in_0" index="0" speed="36.11" length="1000.00" width="3.50" shape="0.00,-5.25 998.50,-5.25"/>
        <lane id="main_in_1" index="1" speed="36.11" length="1000.00" width="3.50" shape="0.00,-1.75 998.50,-1.75"/>
    </edge>
    <edge id="main_out" from="lane_end" to="end" priority="2">
        <lane id="main_out_0" index="0" speed="36.11" length="1250.00" width="3.50" shape="1254.00,-5.25 2500.00,-5.25"/>
        <lane id="main_out_1" index="1" speed="36.11" length="1250.00" width="3.50" shape="1254.00,-1.75 2500.00,-1.75"/>
    </edge>
    <edge id="merge_lane" from="merge" to="lane_end" priority="2">
        <lane id="merge_lane_0" index="0" speed="36.11" length="250.00" width="3.50" acceleration="1" shape="1001.50,-8.75 1246.00,-8.75"/>
        <lane id="merge_lane_1" index="1" speed="36.11" length="250.00" width="3.50" shape="1001.50,-5.25 1246.00,-5.25"/>
        <lane id="merge_lane_2" index="2" speed="36.11" length="250.00" width="3.50" shape="1001.50,-1.75 1246.00,-1.75"/>
    </edge>
    <edge id="ramp" from="ramp_start" to="merge" priority="1" shape="500.00,-60.00 700.00,-30.00 850.00,-12.00 950.00,-7.50 1000.00,-7.00">
        <lane id="ramp_0" index="0" speed="22.22" length="509.09" width="3.50" shape="500.26,-61.73 700.23,-31.73 850.14,-13.75 950.05,-9.25 998.50,-8.77"/>
    </edge>

    <junction id="end" type="dead_end" x="2500.00" y="0.00" incLanes="main_out_0 main_out_1" intLanes="" shape="2500.00,-7.00 2500.00,0.00"/>
    <junction id="lane_end" type="priority" x="1250.00" y="0.00" incLanes="merge_lane_0 merge_lane_1 merge_lane_2" intLanes="" shape="1254.00,0.00 1254.00,-7.00 1250.96,-7.91 1249.04,-9.59 1247.81,-10.24 1246.00,-10.50 1246.00,0.00">
        <request index="0" response="00" foes="00"/>
        <request index="1" response="00" foes="00"/>
    </junction>
    <junction id="merge" type="priority" x="1000.00" y="0.00" incLanes="ramp_0 main_in_0 main_in_1" intLanes="" shape="1001.50,0.00 1001.50,-10.50 998.50,-10.52 998.50,0.00">
        <request index="0" response="000" foes="000"/>
        <request index="1" response="000" foes="000"/>
        <request index="2" response="000" foes="000"/>
    </junction>
    <junction id="ramp_start" type="dead_end" x="500.00" y="-60.00" incLanes="" intLanes="" shape="500.00,-60.00 500.52,-63.46"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-7.00"/>

    <connection from="main_in" to="merge_lane" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from="main_in" to="merge_lane" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from="merge_lane" to="main_out" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from="merge_lane" to="main_out" fromLane="2" toLane="1" dir="s" state="M"/>
    <connection from="ramp" to="merge_lane" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
