<?xml version="1.0"?>
<!--
  File:     aerosonde_prop.xml
  Purpose:  Fixed-pitch 20 in (0.508 m) two-blade pusher propeller of the
            Aerosonde-class UAV model (aircraft/aerosonde/aerosonde.xml).

  Source:   R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory
            and Practice", Princeton University Press, 2012, and the
            book's updated supplement to chapter 4 (propeller thrust and
            torque model):
              D_prop = 20 in = 0.508 m
              C_T(J) = -0.1079 J^2 - 0.06044 J + 0.09357
              C_Q(J) = -0.01664 J^2 + 0.004970 J + 0.005230
            with J = V/(n D) (n in rev/s).  JSBSim wants C_THRUST = C_T and
            C_POWER = C_P = 2 pi C_Q (P = C_P rho n^3 D^5, T = C_T rho n^2 D^4),
            which are the tables below.  Values cross-checked against several
            public transcriptions of the supplement's parameter file
            (aerosonde_parameters.py / .m): identical.

  Deviations from the source and why:
   1. Domain of the tables.  The quadratics are a curve fit to propeller
      data; C_T crosses zero at J = 0.6924 and C_P at J = 0.7295, and beyond
      that the parabolas run away to large negative values that no real
      propeller produces.  The tables therefore follow the quadratics exactly on
      0 <= J <= 0.80 (so the zero-thrust point and the windmill point
      C_P = 0, where a power-off prop settles with a small drag
      C_T = -0.008, are the book's) and JSBSim holds the end values outside
      that range (J < 0 uses the static values, J > 0.8 keeps
      C_T = -0.0238, C_P = -0.0091, which makes the prop spin up and brings J
      back inside the table).  Negative thrust is kept just beyond the zero
      crossing on purpose: it is the physical windmill-brake drag.
   2. ixx (propeller + motor-rotor polar moment of inertia) is 0.006 kg m2,
      3x its physical value.  A 20 in prop of about 90 g as a uniform rod
      gives (1/12) m D^2 = 1.9e-3 kg m2; with the outrunner's rotor the
      physical value is about 2e-3 kg m2.  Why it is raised: JSBSim
      integrates the prop speed explicitly,
        d(omega)/dt = (P_engine - P_prop(omega, J)) / (ixx * omega),
      and the electric engine delivers constant power (no back-EMF
      damping), so the only damping is the prop's own; the measured rpm
      time constant is tau = 0.14 s per 1e-3 kg m2 of ixx, nearly the same
      from 18 to 36 m/s.  At dt = 1/120 s any ixx is stable.  But JSBSim's
      trim (FGPropulsion::GetSteadyState, called for every throttle
      iteration of simulation/do_simple_trim) marches the same equation with
      a fixed dt of 0.5 s, which needs dt/tau < 2 to converge and < 1 to
      converge without oscillating.  With the physical ixx (tau ~ 0.28 s,
      dt/tau ~ 1.8) the full trim failed at every speed tried (ixx =
      0.0005, 0.001 and 0.002: "udot doesn't appear to be trimmable"); it
      worked from ixx = 0.003 on.  ixx = 0.006 gives dt/tau = 0.55-0.62
      (measured from 18 to 36 m/s at 50 m and 1000 m; thinner air higher
      up only lowers it): a monotone rpm iteration with margin, free of the
      small-propeller rpm divergence reported in JSBSim issues #253 / #818.
      Price: at dt = 1/120 s thrust follows a throttle step with a ~0.85 s
      lag (63 %), slower than a real electric drive but still far faster
      than the airframe's speed (phugoid, ~11 s) dynamics.  The airframe
      does not feel the larger inertia: the aircraft model cancels the
      propeller's gyroscopic and reaction moments (see aerosonde.xml).
  Author:   Aerosonde-class model for this project (see aerosonde.xml).
-->
<propeller name="aerosonde_prop_20in">
  <ixx unit="KG*M2"> 0.006 </ixx>
  <diameter unit="M"> 0.508 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>

  <!-- C_T(J) = -0.1079 J^2 - 0.06044 J + 0.09357 -->
  <table name="C_THRUST" type="internal">
    <tableData>
      0.0000   0.09357
      0.0500   0.09028
      0.1000   0.08645
      0.1500   0.08208
      0.2000   0.07717
      0.2500   0.07172
      0.3000   0.06573
      0.3500   0.05920
      0.4000   0.05213
      0.4500   0.04452
      0.5000   0.03638
      0.5500   0.02769
      0.6000   0.01846
      0.6500   0.00870
      0.6924   0.00000
      0.7000  -0.00161
      0.7295  -0.00794
      0.7500  -0.01245
      0.8000  -0.02384
    </tableData>
  </table>

  <!-- C_P(J) = 2 pi (-0.01664 J^2 + 0.004970 J + 0.005230) -->
  <table name="C_POWER" type="internal">
    <tableData>
      0.0000   0.03286
      0.0500   0.03416
      0.1000   0.03494
      0.1500   0.03519
      0.2000   0.03492
      0.2500   0.03413
      0.3000   0.03282
      0.3500   0.03098
      0.4000   0.02862
      0.4500   0.02574
      0.5000   0.02234
      0.5500   0.01841
      0.6000   0.01396
      0.6500   0.00899
      0.6924   0.00436
      0.7000   0.00349
      0.7295   0.00000
      0.7500  -0.00253
      0.8000  -0.00907
    </tableData>
  </table>
</propeller>
