<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Readout" guid="{readout-test-fmu}" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="readout"/>
  <ModelVariables>
    <ScalarVariable name="x1" valueReference="0" causality="local" variability="continuous" initial="exact"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="x2" valueReference="1" causality="local" variability="continuous" initial="exact"><Real start="-0.25"/></ScalarVariable>
    <ScalarVariable name="der(x1)" valueReference="2" causality="local" variability="continuous"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="der(x2)" valueReference="3" causality="local" variability="continuous"><Real derivative="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="4" causality="input" variability="continuous"><Real start="0.1"/></ScalarVariable>
    <ScalarVariable name="y1" valueReference="5" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="y2" valueReference="6" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="6"/><Unknown index="7"/></Outputs>
    <Derivatives><Unknown index="3"/><Unknown index="4"/></Derivatives>
  </ModelStructure>
</fmiModelDescription>
