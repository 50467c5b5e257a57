// Suspension of the quarter car with driver: main spring k_s, shock absorber
// k_a with c_a, bushing k_b with c_b, mount mass m_a and sprung mass m_s.
// In full (rank 2): k_s from the unsprung mass to m_s; k_a and c_a from the
// unsprung mass to the mount mass m_a; the bushing from m_a to m_s.
// Interface of every variant: inputs v_base, a_base, F_top; outputs v, a, F_base.

model SuspensionR0 "Suspension, rank 0: mount and sprung mass move with the unsprung mass"
  parameter Real m_a(unit="kg") = 8 "Mount mass";
  parameter Real m_s(unit="kg") = 420.28 "Sprung mass";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  input Real v_base(unit="m/s") "Velocity of the unsprung mass";
  input Real a_base(unit="m/s2") "Acceleration of the unsprung mass";
  input Real F_top(unit="N") "Compressive force of the seat on the sprung mass";
  output Real v(unit="m/s") "Velocity of the sprung mass";
  output Real a(unit="m/s2") "Acceleration of the sprung mass";
  output Real F_base(unit="N") "Compressive force on the unsprung mass";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + (m_s + m_a)*(a_base + g);
end SuspensionR0;

model SuspensionR1 "Suspension, rank 1: rigid bushing; k_s + k_a and c_a carry the lumped mass m_s + m_a"
  parameter Real k_s(unit="N/m") = 15555 "Main spring stiffness";
  parameter Real k_a(unit="N/m") = 3000 "Shock absorber stiffness";
  parameter Real c_a(unit="N.s/m") = 1772 "Shock absorber damping";
  parameter Real m_a(unit="kg") = 8 "Mount mass";
  parameter Real m_s(unit="kg") = 420.28 "Sprung mass";
  parameter Real p_s = 0 "Progressivity of the main spring, whose force is k_s (x + p_s x^3/x0_s^2): 0 linear, 1 progressive";
  parameter Real x0_s(unit="m") = 0.1 "Deflection at which a progressive main spring's force is twice the linear one";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta(unit="m", start=0) "Suspension deflection, compression positive";
  Real F_s(unit="N") "Compressive force of the main spring";
  input Real v_base(unit="m/s") "Velocity of the unsprung mass";
  input Real a_base(unit="m/s2") "Acceleration of the unsprung mass";
  input Real F_top(unit="N") "Compressive force of the seat on the sprung mass";
  output Real v(unit="m/s", start=0) "Velocity of the sprung mass";
  output Real a(unit="m/s2") "Acceleration of the sprung mass";
  output Real F_base(unit="N") "Compressive force on the unsprung mass";
equation
  der(delta) = v_base - v;
  (m_s + m_a)*der(v) = F_s + k_a*delta + c_a*(v_base - v) - F_top - (m_s + m_a)*g;
  a = der(v);
  F_s = k_s*(delta + p_s*delta^3/x0_s^2);
  F_base = F_s + k_a*delta + c_a*(v_base - v);
end SuspensionR1;

model SuspensionR2 "Suspension, rank 2: main spring, shock absorber, bushing and free mount mass"
  parameter Real k_s(unit="N/m") = 15555 "Main spring stiffness";
  parameter Real k_a(unit="N/m") = 3000 "Shock absorber stiffness";
  parameter Real c_a(unit="N.s/m") = 1772 "Shock absorber damping";
  parameter Real k_b(unit="N/m") = 800000 "Bushing stiffness";
  parameter Real c_b(unit="N.s/m") = 4000 "Bushing damping";
  parameter Real m_a(unit="kg") = 8 "Mount mass";
  parameter Real m_s(unit="kg") = 420.28 "Sprung mass";
  parameter Real p_s = 0 "Progressivity of the main spring, whose force is k_s (x + p_s x^3/x0_s^2): 0 linear, 1 progressive";
  parameter Real x0_s(unit="m") = 0.1 "Deflection at which a progressive main spring's force is twice the linear one";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta_s(unit="m", start=0) "Main spring deflection, compression positive";
  Real delta_a(unit="m", start=0) "Shock absorber deflection, compression positive";
  Real v_a(unit="m/s", start=0) "Velocity of the mount mass";
  Real F_s(unit="N") "Compressive force of the main spring";
  input Real v_base(unit="m/s") "Velocity of the unsprung mass";
  input Real a_base(unit="m/s2") "Acceleration of the unsprung mass";
  input Real F_top(unit="N") "Compressive force of the seat on the sprung mass";
  output Real v(unit="m/s", start=0) "Velocity of the sprung mass";
  output Real a(unit="m/s2") "Acceleration of the sprung mass";
  output Real F_base(unit="N") "Compressive force on the unsprung mass";
  Real F_a(unit="N") "Compressive force of the shock absorber";
  Real F_b(unit="N") "Compressive force of the bushing";
equation
  der(delta_s) = v_base - v;
  der(delta_a) = v_base - v_a;
  F_a = k_a*delta_a + c_a*(v_base - v_a);
  F_b = k_b*(delta_s - delta_a) + c_b*(v_a - v);
  m_a*der(v_a) = F_a - F_b - m_a*g;
  m_s*der(v) = F_s + F_b - F_top - m_s*g;
  a = der(v);
  F_s = k_s*(delta_s + p_s*delta_s^3/x0_s^2);
  F_base = F_s + F_a;
end SuspensionR2;
