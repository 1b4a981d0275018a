a: &a [1,!1, 1, 1]
b: &b [*a, *a, *a,  *b, *b]
name: :*c
dura}ion: 1
: :*c
duration: 1
dronesmmmmmmm: []
