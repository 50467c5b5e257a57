<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="StateSpace" instantiationToken="{statespace-test-fmu}">
  <ModelExchange modelIdentifier="statespace"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="m" valueReference="1" causality="structuralParameter" variability="fixed" start="1"/>
    <UInt64 name="n" valueReference="2" causality="structuralParameter" variability="fixed" start="2"/>
    <UInt64 name="r" valueReference="3" causality="structuralParameter" variability="fixed" start="2"/>
    <Float64 name="A" valueReference="4" causality="parameter" variability="fixed" start="-1 2 0 -3">
      <Dimension valueReference="2"/><Dimension valueReference="2"/>
    </Float64>
    <Float64 name="B" valueReference="5" causality="parameter" variability="fixed" start="1 0.5">
      <Dimension valueReference="2"/><Dimension valueReference="1"/>
    </Float64>
    <Float64 name="C" valueReference="6" causality="parameter" variability="fixed" start="1 0 0.25 1">
      <Dimension valueReference="3"/><Dimension valueReference="2"/>
    </Float64>
    <Float64 name="D" valueReference="7" causality="parameter" variability="fixed" start="0 4">
      <Dimension valueReference="3"/><Dimension valueReference="1"/>
    </Float64>
    <Float64 name="x" valueReference="8" causality="local" variability="continuous" initial="exact" start="0 0">
      <Dimension valueReference="2"/>
    </Float64>
    <Float64 name="der(x)" valueReference="9" causality="local" variability="continuous" derivative="8">
      <Dimension valueReference="2"/>
    </Float64>
    <Float64 name="u" valueReference="10" causality="input" variability="continuous" start="0">
      <Dimension valueReference="1"/>
    </Float64>
    <Float64 name="y" valueReference="11" causality="output" variability="continuous">
      <Dimension valueReference="3"/>
    </Float64>
    <Float64 name="gain" valueReference="12" causality="output" variability="continuous" initial="calculated">
      <Dimension start="3"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <ContinuousStateDerivative valueReference="9"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
  </ModelStructure>
</fmiModelDescription>
