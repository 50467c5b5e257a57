# yaml-language-server: $schema=workflow.schema.json
# IO-MODA of the multiple spring-mass system of Fig. 1, without its ground spring
#
# Walker, Stein & Ulsoy (2000), Section 2, with K_s taken away: the support
# mass m2 floats, so the whole system can move as one rigid body (an
# eigenvalue at s = 0 in every candidate). Subsystem one (m1 on k1, c1) and
# subsystem two (m3 on k2, c2) sit on m2. Unlike the rigid coupling, the force
# F on m1 now moves m2, and through it m3, and m3 moving shows in the velocity
# of m1: IO-MODA has no reason to drop subsystem two. A candidate whose A has
# an eigenvalue at 0 is not Hurwitz, so the paper's Eq. 1 would refuse every
# one of them; `unstable: separate` splits the rigid-body mode off, keeps it,
# and applies Eq. 9 to the Hankel singular values of the stable part. Both
# subsystems are the one Oscillator FMU with different parameters.

system: Fig. 1 spring-mass system, free support
algorithm: io-moda

criteria:
  froi: 100        # rad/s
  alpha: 0.1
  epsilon: 0.12

options:
  unstable: separate   # keep the rigid-body mode; Eq. 9 on the stable part

components:
  - name: Subsystem1
    parameters: {k: 400, c: 4, m: 1}      # k and c exist in the compliant variant only
    variants:
      - fmu: ../fmus/fig1/OscillatorR0.fmu
      - fmu: ../fmus/fig1/OscillatorR1.fmu
  - name: Coupling                        # offered free only: one state, the velocity of m2
    variants:
      - fmu: ../fmus/fig1/CouplingFree.fmu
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

# Nothing holds m2 to the ground (the free coupling ignores v_base and
# a_base), and nothing sits on m3.
hold: [Coupling.v_base, Coupling.a_base, Subsystem2.F_top]
