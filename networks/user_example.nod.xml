<?xml version="1.0" encoding="UTF-8"?>
<!-- A user's own road for the worked example of docs/roads.md: 3000 m along +x. -->
<nodes>
    <node id="a" x="0.0" y="0.0" type="priority"/>
    <node id="b" x="3000.0" y="0.0" type="priority"/>
</nodes>
