name: x
duration: [
