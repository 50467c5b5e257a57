// Tire of the quarter car with driver (Walker, Stein & Ulsoy 2000, Section 4).
// Every variant shares one interface: inputs v_base, a_base, F_top; outputs
// v, a, F_base and deflection. All quantities are small perturbations about
// static equilibrium, positive upwards.

model TireR0 "Tire, rank 0: the unsprung mass moves with the road"
  parameter Real m_us(unit="kg") = 47 "Unsprung mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  input Real v_base(unit="m/s") "Velocity of the road";
  input Real a_base(unit="m/s2") "Acceleration of the road";
  input Real F_top(unit="N") "Compressive force of the suspension on the unsprung mass";
  output Real v(unit="m/s") "Velocity of the unsprung mass";
  output Real a(unit="m/s2") "Acceleration of the unsprung mass";
  output Real F_base(unit="N") "Compressive force on the road";
  output Real deflection(unit="m") "Tire deflection, compression positive";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + m_us*(a_base + g);
  deflection = 0;
end TireR0;

model TireR1 "Tire, rank 1: spring k_t and damper c_t between road and unsprung mass"
  parameter Real k_t(unit="N/m") = 185549 "Tire stiffness";
  parameter Real c_t(unit="N.s/m") = 59 "Tire damping";
  parameter Real m_us(unit="kg") = 47 "Unsprung mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta(unit="m", start=0) "Tire deflection, compression positive";
  input Real v_base(unit="m/s") "Velocity of the road";
  input Real a_base(unit="m/s2") "Acceleration of the road";
  input Real F_top(unit="N") "Compressive force of the suspension on the unsprung mass";
  output Real v(unit="m/s", start=0) "Velocity of the unsprung mass";
  output Real a(unit="m/s2") "Acceleration of the unsprung mass";
  output Real F_base(unit="N") "Compressive force on the road";
  output Real deflection(unit="m") "Tire deflection, compression positive";
equation
  der(delta) = v_base - v;
  m_us*der(v) = k_t*delta + c_t*(v_base - v) - F_top - m_us*g;
  a = der(v);
  F_base = k_t*delta + c_t*(v_base - v);
  deflection = delta;
end TireR1;
