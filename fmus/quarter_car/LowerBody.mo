// Lower body of the quarter car with driver: a compliance to the body below plus the
// mass on top of it. Interface of every variant: inputs v_base, a_base, F_top;
// outputs v, a, F_base.

model LowerBodyR0 "Lower body, rank 0: the lower body mass moves with the seat"
  parameter Real m_c(unit="kg") = 29.25 "Lower body mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  input Real v_base(unit="m/s") "Velocity of the seat";
  input Real a_base(unit="m/s2") "Acceleration of the seat";
  input Real F_top(unit="N") "Compressive force of the upper body on the lower body mass";
  output Real v(unit="m/s") "Velocity of the lower body mass";
  output Real a(unit="m/s2") "Acceleration of the lower body mass";
  output Real F_base(unit="N") "Compressive force on the seat";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + m_c*(a_base + g);
end LowerBodyR0;

model LowerBodyR1 "Lower body, rank 1: spring k_c and damper c_c between the seat and the lower body mass"
  parameter Real k_c(unit="N/m") = 2392.7 "Lower body stiffness";
  parameter Real c_c(unit="N.s/m") = 364.7 "Lower body damping";
  parameter Real m_c(unit="kg") = 29.25 "Lower body mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta(unit="m", start=0) "Lower body deflection, compression positive";
  input Real v_base(unit="m/s") "Velocity of the seat";
  input Real a_base(unit="m/s2") "Acceleration of the seat";
  input Real F_top(unit="N") "Compressive force of the upper body on the lower body mass";
  output Real v(unit="m/s", start=0) "Velocity of the lower body mass";
  output Real a(unit="m/s2") "Acceleration of the lower body mass";
  output Real F_base(unit="N") "Compressive force on the seat";
equation
  der(delta) = v_base - v;
  m_c*der(v) = k_c*delta + c_c*(v_base - v) - F_top - m_c*g;
  a = der(v);
  F_base = k_c*delta + c_c*(v_base - v);
end LowerBodyR1;
