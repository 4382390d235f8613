"""The Predictive Safety Model (Tafrishi, Ravankar, Hirata). Pure computation: no MuJoCo import."""
