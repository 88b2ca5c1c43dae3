# The study's compensated law (Eqs. 9, 14, 16, 17): the commanded radius is scheduled by the
# rotated angle measured while driving. Needs the coefficients a stage=fit job wrote.
law: compensated
coefficients: null   # path of coefficients.json (required)
method: radius       # radius: epsilon = turning-radius error (ours); source: the study's position error
use_alpha: true      # false: drive with the a, b compensation alone (the alpha pass)
