# Paper Table A1, validation physics: dt = 0.01 s, alpha = 40, rho_0 = 25 m, rho_G = 5 m.
# The values are the defaults of shepherd.physics.PhysicsParams and ScenarioParams (their one home),
# which the schema EnvConfig (shepherd/config.py) is derived from; this option changes none of them.
# Override any on the command line, e.g. env.physics.sigma=3.6 env.goal.radius=4.
{}
