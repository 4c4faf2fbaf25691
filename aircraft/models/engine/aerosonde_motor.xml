<?xml version="1.0"?>
<!--
  File:     aerosonde_motor.xml
  Purpose:  Electric drive of the Aerosonde-class UAV model
            (aircraft/aerosonde/aerosonde.xml).
  Model:    JSBSim <electric_engine>: shaft power = power * fcs/throttle-pos-norm,
            independent of rpm; the propeller (aerosonde_prop.xml) finds the
            rpm at which it absorbs that power.
  Rating:   1200 W, the shaft power of the real Aerosonde's ~1.2 kW (1.6 hp)
            24 cc piston engine.
  Deviation from the source: Beard & McLain's updated supplement drives the
            prop with a brushless DC motor (KV = 145 rpm/V, R = 0.042 ohm,
            i0 = 1.5 A, 12 cells / 44.4 V) whose voltage is the throttle.  This
            model uses JSBSim's constant-power electric engine instead (one
            power figure, robust at dt 1/120), so throttle maps linearly to shaft power and not
            to motor voltage: the trim throttles are not the book's.
-->
<electric_engine name="aerosonde_electric_1200W">
  <power unit="WATTS"> 1200.0 </power>
</electric_engine>
