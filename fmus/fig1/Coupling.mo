// The coupling of the paper's Fig. 1 system: the support mass m_2, on which
// both subsystems sit, held to the ground by the spring K_s (with a light
// damper c_s). When K_s is rigid the support cannot move, so a force on
// subsystem one never reaches subsystem two, and subsystem two never shows
// in subsystem one: the case the paper uses to motivate IO-MODA. Without K_s
// (CouplingFree) the support floats: the whole system has a rigid-body mode
// at s = 0, and a force on subsystem one reaches subsystem two through m_2.
// Interface of every variant: inputs v_base, a_base (the ground), F_top_1 and
// F_top_2 (the compressive forces of the two subsystems); outputs v, a, F_base.

model CouplingR0 "Coupling, rank 0: K_s rigid, the support moves with the ground"
  parameter Real m_2(unit="kg") = 2 "Support mass";
  input Real v_base(unit="m/s") "Velocity of the ground";
  input Real a_base(unit="m/s2") "Acceleration of the ground";
  input Real F_top_1(unit="N") "Compressive force of subsystem one on the support";
  input Real F_top_2(unit="N") "Compressive force of subsystem two on the support";
  output Real v(unit="m/s") "Velocity of the support";
  output Real a(unit="m/s2") "Acceleration of the support";
  output Real F_base(unit="N") "Compressive force on the ground";
equation
  v = v_base;
  a = a_base;
  F_base = F_top_1 + F_top_2 + m_2*a_base;
end CouplingR0;

model CouplingR1 "Coupling, rank 1: K_s compliant"
  parameter Real K_s(unit="N/m") = 1000 "Coupling stiffness";
  parameter Real c_s(unit="N.s/m") = 10 "Coupling damping";
  parameter Real m_2(unit="kg") = 2 "Support mass";
  Real delta(unit="m", start=0) "Deflection of K_s, compression positive";
  input Real v_base(unit="m/s") "Velocity of the ground";
  input Real a_base(unit="m/s2") "Acceleration of the ground";
  input Real F_top_1(unit="N") "Compressive force of subsystem one on the support";
  input Real F_top_2(unit="N") "Compressive force of subsystem two on the support";
  output Real v(unit="m/s", start=0) "Velocity of the support";
  output Real a(unit="m/s2") "Acceleration of the support";
  output Real F_base(unit="N") "Compressive force on the ground";
equation
  der(delta) = v_base - v;
  m_2*der(v) = K_s*delta + c_s*(v_base - v) - F_top_1 - F_top_2;
  a = der(v);
  F_base = K_s*delta + c_s*(v_base - v);
end CouplingR1;

model CouplingFree "Coupling, free body: no K_s, the support mass floats"
  parameter Real m_2(unit="kg") = 2 "Support mass";
  input Real v_base(unit="m/s") "Velocity of the ground (nothing joins the support to it)";
  input Real a_base(unit="m/s2") "Acceleration of the ground (nothing joins the support to it)";
  input Real F_top_1(unit="N") "Compressive force of subsystem one on the support";
  input Real F_top_2(unit="N") "Compressive force of subsystem two on the support";
  output Real v(unit="m/s", start=0) "Velocity of the support";
  output Real a(unit="m/s2") "Acceleration of the support";
  output Real F_base(unit="N") "Compressive force on the ground: none, nothing holds the support";
equation
  m_2*der(v) = -F_top_1 - F_top_2;
  a = der(v);
  F_base = 0;
end CouplingFree;
