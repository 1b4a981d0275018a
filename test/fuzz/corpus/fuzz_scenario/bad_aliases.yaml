a: &a [1, 1, 1, 1]
b: &b [*a, *a, *a, *a]
c: &c [*b, *b, *b, *b]
name: *c
duration: 1
drones: []
