"""The method: the contact law, the controllers (the built-in laws as affine data), the design
procedure (Lemma 5.1, Sec. V), its certificate and the robust design.
"""
