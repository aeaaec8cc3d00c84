# Quartz gravel as clumps of the shipped 10-sphere template (templates/gravel10.txt), three
# size classes by minor-axis diameter within the study's 3.15-5.60 mm, equal mass fractions
# (the study scales one fitted cluster to each class). Table 10 parameters; gravel has no
# rolling friction.
material gravel  density 2760 kg/m3 youngs 60 GPa   poisson 0.25
material steel   density 7850 kg/m3 youngs 208 GPa  poisson 0.30
material acrylic density 1200 kg/m3 youngs 2.2 GPa  poisson 0.37

contact gravel gravel  kn 1e5 N/m en 0.8676 mu 0.5381
contact gravel acrylic kn 1e5 N/m en 0.5334 mu 0.3710
contact gravel steel   kn 1e5 N/m en 0.3966 mu 0.5461

template g35 clump file templates/gravel10.txt minor 3.5 mm material gravel
template g45 clump file templates/gravel10.txt minor 4.5 mm material gravel
template g53 clump file templates/gravel10.txt minor 5.3 mm material gravel
