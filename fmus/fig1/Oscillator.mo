// A generic compliance-plus-mass component: spring k and damper c from the
// body below to the mass m. Used for the two subsystems of the paper's Fig. 1
// system and, instantiated many times with different parameters, for chains.
// Interface of every variant: inputs v_base, a_base, F_top; outputs v, a, F_base.

model OscillatorR0 "Oscillator, rank 0: the mass moves with the body below"
  parameter Real m(unit="kg") = 1 "Mass";
  input Real v_base(unit="m/s") "Velocity of the body below";
  input Real a_base(unit="m/s2") "Acceleration of the body below";
  input Real F_top(unit="N") "Compressive force of the element above on the mass";
  output Real v(unit="m/s") "Velocity of the mass";
  output Real a(unit="m/s2") "Acceleration of the mass";
  output Real F_base(unit="N") "Compressive force on the body below";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + m*a_base;
end OscillatorR0;

model OscillatorR1 "Oscillator, rank 1: spring k and damper c between the body below and the mass"
  parameter Real k(unit="N/m") = 400 "Stiffness";
  parameter Real c(unit="N.s/m") = 4 "Damping";
  parameter Real m(unit="kg") = 1 "Mass";
  Real delta(unit="m", start=0) "Deflection, compression positive";
  input Real v_base(unit="m/s") "Velocity of the body below";
  input Real a_base(unit="m/s2") "Acceleration of the body below";
  input Real F_top(unit="N") "Compressive force of the element above on the mass";
  output Real v(unit="m/s", start=0) "Velocity of the mass";
  output Real a(unit="m/s2") "Acceleration of the mass";
  output Real F_base(unit="N") "Compressive force on the body below";
equation
  der(delta) = v_base - v;
  m*der(v) = k*delta + c*(v_base - v) - F_top;
  a = der(v);
  F_base = k*delta + c*(v_base - v);
end OscillatorR1;
