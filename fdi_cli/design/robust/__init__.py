"""Ch. 8 of Ding 2008: residual generators robust against norm-bounded, polytopic and stochastic model uncertainty."""
