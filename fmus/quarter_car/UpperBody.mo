// Upper body of the quarter car with driver: a compliance to the body below plus the
// mass on top of it. Interface of every variant: inputs v_base, a_base, F_top;
// outputs v, a, F_base.

model UpperBodyR0 "Upper body, rank 0: the head mass moves with the lower body"
  parameter Real m_d(unit="kg") = 5.85 "Upper body (head) mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  input Real v_base(unit="m/s") "Velocity of the lower body";
  input Real a_base(unit="m/s2") "Acceleration of the lower body";
  input Real F_top(unit="N") "Compressive force of the element above (none in the example) on the head mass";
  output Real v(unit="m/s") "Velocity of the head mass";
  output Real a(unit="m/s2") "Acceleration of the head mass";
  output Real F_base(unit="N") "Compressive force on the lower body";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + m_d*(a_base + g);
end UpperBodyR0;

model UpperBodyR1 "Upper body, rank 1: spring k_d and damper c_d between the lower body and the head mass"
  parameter Real k_d(unit="N/m") = 14728.4 "Upper body stiffness";
  parameter Real c_d(unit="N.s/m") = 145.9 "Upper body damping";
  parameter Real m_d(unit="kg") = 5.85 "Upper body (head) mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta(unit="m", start=0) "Upper body deflection, compression positive";
  input Real v_base(unit="m/s") "Velocity of the lower body";
  input Real a_base(unit="m/s2") "Acceleration of the lower body";
  input Real F_top(unit="N") "Compressive force of the element above (none in the example) on the head mass";
  output Real v(unit="m/s", start=0) "Velocity of the head mass";
  output Real a(unit="m/s2") "Acceleration of the head mass";
  output Real F_base(unit="N") "Compressive force on the lower body";
equation
  der(delta) = v_base - v;
  m_d*der(v) = k_d*delta + c_d*(v_base - v) - F_top - m_d*g;
  a = der(v);
  F_base = k_d*delta + c_d*(v_base - v);
end UpperBodyR1;
