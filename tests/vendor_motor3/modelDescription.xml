<?xml version="1.0" encoding="UTF-8"?>
<!-- Template: build.py puts the build's CoSimulation or ModelExchange element in place of the
     placeholder below. Value references follow the enum in VendorMotor3.c. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="VendorMotor3"
  instantiationToken="{3b0d6c52-8f0e-4a3e-b1c4-7a9e2f5d0c13}"
  description="A supplier's DC gear motor, FMI 3.0 (hand-written C test FMU): speed in rpm, load torque braking-positive"
  generationTool="hand-written C"
  variableNamingConvention="structured">

  $interface

  <UnitDefinitions>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="rpm"><BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rad/s2"><BaseUnit s="-2" rad="1"/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
    <Unit name="A/s"><BaseUnit s="-1" A="1"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="H"><BaseUnit kg="1" m="2" s="-2" A="-2"/></Unit>
    <Unit name="N.m/A"><BaseUnit kg="1" m="2" s="-2" A="-1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <DefaultExperiment startTime="0" stopTime="5" stepSize="1e-4"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="Voltage" valueReference="1" causality="input" variability="continuous" unit="V" start="0" description="supply voltage"/>
    <Float64 name="LoadTorque" valueReference="2" causality="input" variability="continuous" unit="N.m" start="0" description="load torque on the output shaft, braking positive"/>
    <Float64 name="SpeedRpm" valueReference="3" causality="output" variability="continuous" unit="rpm" description="output shaft speed"/>
    <Float64 name="ShaftAngle" valueReference="4" causality="output" variability="continuous" unit="rad" description="output shaft angle"/>
    <Float64 name="ArmatureCurrent" valueReference="5" causality="output" variability="continuous" unit="A" description="armature current"/>
    <Float64 name="armature.i" valueReference="6" causality="local" variability="continuous" initial="exact" unit="A" start="0" description="state: armature current"/>
    <Float64 name="shaft.w" valueReference="7" causality="local" variability="continuous" initial="exact" unit="rad/s" start="0" description="state: output shaft speed"/>
    <Float64 name="shaft.phi" valueReference="8" causality="local" variability="continuous" initial="exact" unit="rad" start="0" description="state: output shaft angle"/>
    <Float64 name="der(armature.i)" valueReference="9" causality="local" variability="continuous" unit="A/s" derivative="6"/>
    <Float64 name="der(shaft.w)" valueReference="10" causality="local" variability="continuous" unit="rad/s2" derivative="7"/>
    <Float64 name="der(shaft.phi)" valueReference="11" causality="local" variability="continuous" unit="rad/s" derivative="8"/>
    <Float64 name="R_a" valueReference="12" causality="parameter" variability="fixed" unit="Ohm" start="1.5" description="armature resistance"/>
    <Float64 name="L_a" valueReference="13" causality="parameter" variability="fixed" unit="H" start="1.5e-3" description="armature inductance"/>
    <Float64 name="K_m" valueReference="14" causality="parameter" variability="fixed" unit="N.m/A" start="0.03" description="torque constant = back-emf constant"/>
    <Float64 name="J_m" valueReference="15" causality="parameter" variability="fixed" unit="kg.m2" start="2e-5" description="rotor inertia"/>
    <Float64 name="B_m" valueReference="16" causality="parameter" variability="fixed" unit="N.m.s/rad" start="0" description="rotor viscous loss"/>
    <Float64 name="GearRatio" valueReference="17" causality="parameter" variability="fixed" unit="1" start="30" description="gear ratio, rotor speed / shaft speed"/>
    <Float64 name="GearEfficiency" valueReference="18" causality="parameter" variability="fixed" unit="1" start="0.85" description="gear efficiency"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="3" dependencies="7"/>
    <Output valueReference="4" dependencies="8"/>
    <Output valueReference="5" dependencies="6"/>
    <ContinuousStateDerivative valueReference="9" dependencies="1 6 7"/>
    <ContinuousStateDerivative valueReference="10" dependencies="2 6 7"/>
    <ContinuousStateDerivative valueReference="11" dependencies="7"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="9"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
  </ModelStructure>
</fmiModelDescription>
