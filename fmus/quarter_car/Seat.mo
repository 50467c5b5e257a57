// Seat of the quarter car with driver: a compliance to the body below plus the
// mass on top of it. Interface of every variant: inputs v_base, a_base, F_top;
// outputs v, a, F_base.

model SeatR0 "Seat, rank 0: the seat mass moves with the sprung mass"
  parameter Real m_e(unit="kg") = 14.62 "Seat mass (with the driver's hips)";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  input Real v_base(unit="m/s") "Velocity of the sprung mass";
  input Real a_base(unit="m/s2") "Acceleration of the sprung mass";
  input Real F_top(unit="N") "Compressive force of the lower body on the seat mass";
  output Real v(unit="m/s") "Velocity of the seat mass";
  output Real a(unit="m/s2") "Acceleration of the seat mass";
  output Real F_base(unit="N") "Compressive force on the sprung mass";
equation
  v = v_base;
  a = a_base;
  F_base = F_top + m_e*(a_base + g);
end SeatR0;

model SeatR1 "Seat, rank 1: spring k_e and damper c_e between the sprung mass and the seat mass"
  parameter Real k_e(unit="N/m") = 70000 "Seat stiffness";
  parameter Real c_e(unit="N.s/m") = 150 "Seat damping";
  parameter Real m_e(unit="kg") = 14.62 "Seat mass (with the driver's hips)";
  parameter Real g(unit="m/s2") = 0 "Gravitational acceleration: 9.81 for the car at rest under its weight, 0 for the paper's models";
  Real delta(unit="m", start=0) "Seat deflection, compression positive";
  input Real v_base(unit="m/s") "Velocity of the sprung mass";
  input Real a_base(unit="m/s2") "Acceleration of the sprung mass";
  input Real F_top(unit="N") "Compressive force of the lower body on the seat mass";
  output Real v(unit="m/s", start=0) "Velocity of the seat mass";
  output Real a(unit="m/s2") "Acceleration of the seat mass";
  output Real F_base(unit="N") "Compressive force on the sprung mass";
equation
  der(delta) = v_base - v;
  m_e*der(v) = k_e*delta + c_e*(v_base - v) - F_top - m_e*g;
  a = der(v);
  F_base = k_e*delta + c_e*(v_base - v);
end SeatR1;
