# yaml-language-server: $schema=workflow.schema.json
# IO-MODA of the multiple spring-mass system of Fig. 1, coupling rigid
#
# Walker, Stein & Ulsoy (2000), Section 2: the support mass m2 sits on the
# ground through K_s; subsystem one (m1 on k1, c1) and subsystem two (m3 on k2,
# c2) sit on m2. With K_s rigid, the force F on m1 cannot reach subsystem two
# and subsystem two cannot show at an output of subsystem one, so IO-MODA drops
# subsystem two (MODA and Extended MODA keep it). Both subsystems are the one
# Oscillator FMU with different parameters.

system: Fig. 1 spring-mass system, rigid coupling
algorithm: io-moda

criteria:
  froi: 100        # rad/s
  alpha: 0.1
  epsilon: 0.12

components:
  - name: Subsystem1
    parameters: {k: 400, c: 4, m: 1}      # k and c exist in the compliant variant only
    variants:
      - fmu: ../fmus/fig1/OscillatorR0.fmu
      - fmu: ../fmus/fig1/OscillatorR1.fmu
  - name: Coupling                        # offered rigid only
    variants:
      - fmu: ../fmus/fig1/CouplingR0.fmu
        parameters: {m_2: 2}
  - name: Subsystem2
    parameters: {k: 250, c: 3, m: 1.5}
    variants:
      - fmu: ../fmus/fig1/OscillatorR0.fmu
      - fmu: ../fmus/fig1/OscillatorR1.fmu

connections:
  - Coupling.v -> Subsystem1.v_base
  - Coupling.a -> Subsystem1.a_base
  - Coupling.v -> Subsystem2.v_base
  - Coupling.a -> Subsystem2.a_base
  - {from: Subsystem1.F_base, to: Coupling.F_top_1}
  - {from: Subsystem2.F_base, to: Coupling.F_top_2}

inputs:
  F: Subsystem1.F_top

outputs:
  v1: Subsystem1.v

# The ground does not move, and nothing sits on m3.
hold: [Coupling.v_base, Coupling.a_base, Subsystem2.F_top]
