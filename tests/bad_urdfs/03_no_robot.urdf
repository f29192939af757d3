<?xml version="1.0"?>
<model name="bad">
  <link name="base"/>
</model>
